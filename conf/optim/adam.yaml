# Adam with a step-wise StepLR, as the paper's Section 4.1.
# Initial learning rate (paper: 1e-4).
lr: 1.0e-4
# Learning rate of the encoder as a multiple of lr (1.0: one rate for the whole network, as
# the paper). Below 1 fine-tunes a pretrained encoder (model.encoder.pretrained) more gently
# than the layers trained from scratch, so its flow features survive the first steps; 0
# freezes it (its BatchNorm statistics still follow the pose data).
encoder_lr_scale: 1.0
# Adam betas (paper: 0.9, 0.99).
betas: [0.9, 0.99]
# L2 weight decay (paper: 4e-4).
weight_decay: 4.0e-4
# Optimiser steps between learning-rate decays (paper: halved every 60k iterations).
step_size: 60000
# Factor applied to the learning rate every step_size steps (paper: 0.5).
gamma: 0.5
