# CNN-BiLSTM autoencoder of the point-of-grasp task (thesis §3.3.1, Fig. 3.6):
# 7 depth frames (100x100) -> the object mask. Layer sizes and why each
# departure from the thesis's literal net: docs/grasp.md.
# teleintent train --config configs/models/autoencoder.yaml
name: autoencoder
seed: 1
data:
  file: data/grasp.h5
  window: 7
  stride: 7          # non-overlapping windows (docs/performance.md)
  input: table       # height above the empty table (the first net: depth)
  flip: true         # training augmentation: mirrored and shifted windows
  shift_px: 12
model:
  kind: conv_bilstm_ae
  space_to_depth: true
  batch_norm: true
  coords: true
  feature_relu: false
  decode_last: true  # all 7 targets are the same mask
  frame_chunk: 64
  skips: true        # U-Net skips into the decoder: sharp outlines (docs/grasp.md)
  loss: bce          # the thesis's MSE is reported beside it (Table 4.4)
train:
  epochs: 20
  batch_size: 32     # thesis Table 4.4: 64; docs/grasp.md
  lr: 0.002
  patience: 5
