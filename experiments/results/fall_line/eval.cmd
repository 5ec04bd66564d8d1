# 20 unseen seeded tops (envs.evaluate's default seeds 1000000:1000020), drawn once the model had been chosen on the validation tops (seeds 500000-500003) and its config fixed; run once
nice -n 10 python -m envs.evaluate --policy experiments/results/fall_line/best_model.zip --json experiments/results/fall_line/eval.json --csv experiments/results/fall_line/eval.csv
nice -n 10 python experiments/fall_line_ceiling.py > experiments/results/fall_line/ceiling.txt
