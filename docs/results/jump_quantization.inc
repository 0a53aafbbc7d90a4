.. list-table:: Pixel-quantisation offsets (projected camera, resolution 200)
   :header-rows: 1

   * - offset (px)
     - status
     - distance est. (truth 15)
     - gravity est. (truth 49.05)
     - landed on the platform
     - aim error %
   * - -0.50
     - landed
     - 15.229
     - 49.0503
     - yes
     - +0.21
   * - -0.46
     - landed
     - 15.249
     - 49.0489
     - yes
     - +0.12
   * - -0.42
     - landed
     - 15.130
     - 49.0498
     - yes
     - +0.08
   * - -0.38
     - landed
     - 15.110
     - 49.0507
     - yes
     - +0.12
   * - -0.34
     - landed
     - 15.041
     - 49.0506
     - yes
     - +0.19
   * - -0.30
     - landed
     - 15.080
     - 49.0508
     - yes
     - +0.06
   * - -0.26
     - landed
     - 14.982
     - 49.0495
     - yes
     - +0.05
   * - -0.22
     - landed
     - 15.083
     - 49.0493
     - yes
     - -0.19
   * - -0.18
     - landed
     - 15.089
     - 49.0504
     - yes
     - +0.23
   * - -0.14
     - landed
     - 14.874
     - 49.0495
     - yes
     - -0.21
   * - -0.10
     - landed
     - 15.008
     - 49.0508
     - yes
     - -0.06
   * - -0.06
     - landed
     - 15.090
     - 49.0505
     - yes
     - -0.03
   * - -0.02
     - landed
     - 14.582
     - 49.0500
     - yes
     - +0.35
   * - +0.02
     - landed
     - 15.164
     - 49.0501
     - yes
     - +0.41
   * - +0.06
     - landed
     - 14.986
     - 49.0494
     - yes
     - +0.50
   * - +0.10
     - landed
     - 15.086
     - 49.0498
     - yes
     - +0.34
   * - +0.14
     - landed
     - 14.886
     - 49.0495
     - yes
     - +0.33
   * - +0.18
     - landed
     - 15.004
     - 49.0501
     - yes
     - +0.40
   * - +0.22
     - landed
     - 14.890
     - 49.0497
     - yes
     - +0.10
   * - +0.26
     - landed
     - 15.312
     - 49.0492
     - yes
     - +0.41
   * - +0.30
     - landed
     - 15.156
     - 49.0495
     - yes
     - +0.10
   * - +0.34
     - landed
     - 14.867
     - 49.0503
     - yes
     - +0.20
   * - +0.38
     - landed
     - 15.132
     - 49.0504
     - yes
     - +0.23
   * - +0.42
     - landed
     - 15.417
     - 49.0496
     - yes
     - +0.38
   * - +0.46
     - landed
     - 15.393
     - 49.0498
     - yes
     - +0.08
   * - +0.50
     - landed
     - 15.229
     - 49.0503
     - yes
     - +0.21
