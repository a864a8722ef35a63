"""python -m experiments.do_loop_analysis [--K 25 --Ti-min 2.88 ...] [--out DIR] [--store DIR] [--plot-only]"""
from .run import main

main()
