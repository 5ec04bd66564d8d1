python experiments/compare_whole_part.py --printers mk3s
