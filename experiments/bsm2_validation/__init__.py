"""The BSM2 plant's validation against the IWA BSM2 ring test, unit by unit.

``python -m experiments.bsm2_validation``
"""
