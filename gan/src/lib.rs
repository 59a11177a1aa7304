//! CUT/QS-Attn GAN in Burn: networks, losses, training, checkpoints, map cleaning and FID.
