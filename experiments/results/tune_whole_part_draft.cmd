python experiments/tune_whole_part.py --parts terrain --quality draft
