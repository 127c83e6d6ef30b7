# Trains stage 1 on one sim task within minutes on 2 CPU cores.
sim:
  cameras: false
  image_size: 96
demos:
  episodes: 60
  workers: 2
