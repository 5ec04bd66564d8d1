python experiments/tune_whole_part.py
