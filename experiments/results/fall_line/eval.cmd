# 20 unseen seeded tops (envs.evaluate's default seeds 1000000:1000020, first drawn after the configs and the model were committed)
nice -n 10 python -m envs.evaluate --policy experiments/results/fall_line/best_model.zip --json experiments/results/fall_line/eval.json --csv experiments/results/fall_line/eval.csv
