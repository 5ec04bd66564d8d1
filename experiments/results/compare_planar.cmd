python experiments/compare_planar.py examples/dome.npy examples/wave.npy examples/saddle.npy
