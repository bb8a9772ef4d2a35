model:
  image_size: 64
  image_channels:
  - 16
  - 32
  - 64
  - 128
  sound_channels:
  - 32
  - 64
  - 128
  hidden_dim: 256
  proj_hidden: 128
  embed_dim: 32
  n_frames: 100
  n_mfcc: 40
  norm: group
epochs: 30
batch_size: 256
lr: 0.001
weight_decay: 1.0e-05
temperature: 0.25
alpha_contrastive: 1.0
alpha_bce: 1.0
val_fraction: 0.1
image_shift: 2
seed: 0
device: auto
num_threads: 2
