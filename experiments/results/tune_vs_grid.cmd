python experiments/tune_vs_grid.py
