# Adam with a step-wise StepLR, as the paper's Section 4.1.
# Initial learning rate (paper: 1e-4).
lr: 1.0e-4
# Encoder learning rate as a multiple of lr, in [0, 1] (paper: 1.0, one rate); below 1
# fine-tunes a pretrained encoder gently, 0 freezes its weights (not its BatchNorm statistics).
encoder_lr_scale: 1.0
# Adam betas (paper: 0.9, 0.99).
betas: [0.9, 0.99]
# L2 weight decay (paper: 4e-4).
weight_decay: 4.0e-4
# Optimiser steps between learning-rate decays (paper: halved every 60k iterations).
step_size: 60000
# Factor applied to the learning rate every step_size steps (paper: 0.5).
gamma: 0.5
