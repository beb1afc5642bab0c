# MJX (JAX) physics: the slow path on a CPU, the one that carries a task to accelerators.
name: mjx
num_threads: 0
x64: false
num_devices: 1
