python experiments/time_vs_klipper.py
