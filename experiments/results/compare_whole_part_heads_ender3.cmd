python experiments/compare_whole_part.py --printers ender3
