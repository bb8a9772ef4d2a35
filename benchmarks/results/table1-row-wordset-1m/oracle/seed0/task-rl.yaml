image_features: 128
sound_features: 64
sound_channels:
- 16
- 32
- 64
hidden: 128
aux_image_coef: 1.0
aux_sound_coef: 1.0
aux_epochs: 1
