name: native
num_threads: 0
