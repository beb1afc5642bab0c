name: native
num_threads: 0
x64: false
num_devices: 1
