"""Other ways to mesh a surface, for comparison: pydelatin, the decimators, uniform and random.

The grid-point baselines (``uniform``, ``random``, ``pydelatin``) register as optimizer methods;
the decimators (fast-simplification, Open3D) mesh the full grid and simplify it
(:mod:`surfopt.baselines.decimators`).
"""
