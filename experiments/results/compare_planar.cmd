python experiments/compare_planar.py ../shared/surfaces/dome.npy ../shared/surfaces/wave.npy ../shared/surfaces/saddle.npy
