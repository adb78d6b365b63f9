# Visual saliency map (seed paper): VSM = 1/4·[R(I)+R(C)+R(O)+R(M)].
base: avsm1
name: vsm
description: Visual saliency VSM = 1/4 Σ R(CM) over I, C, O, M (seed paper).
channels: [intensity, color, orientation, motion]
output: vsm
