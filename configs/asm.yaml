# Auditory saliency map (seed paper): ASM = R(A), the auditory conspicuity map.
base: avsm1
name: asm
description: Auditory saliency ASM = R(CM_A) from spherical-harmonic beamforming (seed paper).
channels: [audio]
output: asm
