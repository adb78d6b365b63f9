# AVSM2 (seed paper): late fusion, 1/2·[R(VSM) + R(A)].
base: avsm1
name: avsm2
description: Audio-visual saliency AVSM2 = 1/2 [R(VSM) + R(A)] (seed paper, late fusion).
output: avsm2
