# LSTM-MDN of the point-of-grasp task (thesis §3.3.2, Fig. 3.7, Table 4.5):
# hand LSTM -> 5-component MDN over the contact pixel + palm-normal head,
# trained on the mixture times the frozen autoencoder's decoded object mask
# (model.mask_prior: the scene encoder as a prior over where a grasp can land,
# not an input); its prediction is the most probable pixel on an object.
# docs/grasp.md says why each choice, and how the thesis's net (the encoder
# latent as an input) and the hand-only net compare.
# teleintent train --config configs/models/lstm_mdn.yaml
# The hand-only net (the reproduction's Table 4.6 ablation):
#   --set model.encoder=false --set model.mask_prior=false
name: lstm_mdn
seed: 1
data:
  autoencoder_run: latest   # newest experiments/runs/autoencoder-*; or a run folder
  stride: 1
  hand_features: camera_frame  # hand, velocity and palm normal in the camera frame: any camera pose (docs/grasp.md)
model:
  kind: lstm_mdn
  encoder: true             # the frozen encoder's decoded mask ...
  scene: mask
  heads: 0                  # ... not read as an input (with the latent as input the MDN memorises the training scenes)
  mask_prior: true          # ... but as the prior it is trained through
  components: 5             # thesis
  palm_weight: 1.0
train:
  epochs: 60
  batch_size: 32            # thesis Table 4.5
  lr: 0.001
  patience: 10
