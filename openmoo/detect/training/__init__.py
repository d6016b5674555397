"""Training and measuring the miniowl detector on rendered simulator scenes.

This is the one part of ``openmoo.detect`` that uses the simulator (to render training and
benchmark scenes); the runtime backends next to it know images and queries only.

    scenes.py   render a scene of catalog objects with its boxes (training and the benchmark)
    train.py    `moo train-detector`
    bench.py    `moo bench-detector`
"""
