# Test-sized preset: everything runs in seconds on 2 CPU cores.
sim:
  cameras: false
  image_size: 48
demos:
  episodes: 4
  workers: 1
