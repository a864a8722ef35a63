"""Controllers of wwtp-bench, all behind the ``Controller`` interface of ``plant.simulation.contract``.

``controllers.make("itpi", instruction_time_d=90)`` builds one by name (or import path),
``controllers.spec(...)`` gives the same as data for a study's settings, ``controllers.available()``
lists the registered names, ``controllers.check_controller(obj)`` checks any object against the
contract (as Gymnasium's ``check_env`` checks an environment).
"""
from .check import ContractError, check_controller
from .registry import ControllerContext, ControllerSpec, available, make, register, spec

__all__ = ["make", "spec", "available", "register", "ControllerSpec", "ControllerContext", "check_controller",
           "ContractError"]
