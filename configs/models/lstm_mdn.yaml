# LSTM-MDN of the point-of-grasp task (thesis §3.3.2, Fig. 3.7, Table 4.5):
# hand LSTM (+ the frozen autoencoder encoder's latent with model.encoder:
# true, the thesis's net) -> 5-component MDN over the contact pixel +
# palm-normal head.
# teleintent train --config configs/models/lstm_mdn.yaml
name: lstm_mdn
seed: 1
data:
  autoencoder_run: latest   # newest experiments/runs/autoencoder-*; or a run folder
  stride: 1
model:
  kind: lstm_mdn
  encoder: false            # hand only: with the thesis's frozen encoder latent (true) the MDN memorises
                            # the training scenes (docs/grasp.md; Table 4.6 ablation in the reproduction)
  components: 5             # thesis
  palm_weight: 1.0
train:
  epochs: 60
  batch_size: 32            # thesis Table 4.5
  lr: 0.001
  patience: 10
