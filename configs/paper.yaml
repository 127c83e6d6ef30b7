# The paper's scale (GPU): images, wide model, batch 64.
sim:
  cameras: true
  image_size: 96
demos:
  episodes: 60
  workers: 2
