"""Pipelines: the workflows a user runs, as library functions over files and arrays.

Each pipeline is the one implementation that the command line, the live runtime, the demo, the benchmarks
and the experiments call: it reads the inputs, composes the layers below (structured light, boards,
fitting, the simulator, file formats) and returns the object that :func:`diffprocam.save` writes. Long
pipelines report progress through an optional ``progress(text)`` callback; they never print.
"""
