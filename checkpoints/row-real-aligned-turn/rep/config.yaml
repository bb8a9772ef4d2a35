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
  word_bins: 0
  word_hidden: 64
  norm: group
epochs: 10
batch_size: 256
lr: 0.0005
weight_decay: 1.0e-05
temperature: 0.25
alpha_contrastive: 1.0
alpha_bce: 1.0
val_fraction: 0.1
image_shift: 2
image_augment: 0.0
image_zoom: 0.15
image_jitter: 0.25
sound_augment: 0.5
sound_vtlp: 0.15
sound_band_limit_p: 0.3
seed: 0
device: auto
num_threads: 1
proxy_steps: 0
