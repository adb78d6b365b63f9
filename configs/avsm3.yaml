# AVSM3 (seed paper): R(VSM) + R(A) + R(VSM)·R(A), rescaled to [0, 1] (fusion.avsm3_rescale).
base: avsm1
name: avsm3
description: Audio-visual saliency AVSM3 = R(VSM) + R(A) + R(VSM)·R(A), rescaled (seed paper).
output: avsm3
