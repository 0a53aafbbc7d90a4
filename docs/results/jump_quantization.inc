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
     - 15.125
     - 49.0501
     - yes
     - +0.09
   * - -0.46
     - landed
     - 15.225
     - 49.0497
     - yes
     - -1.40
   * - -0.42
     - identification failed
     - nan
     - nan
     - yes
     - -100.00
   * - -0.38
     - landed
     - 15.012
     - 49.0502
     - yes
     - -0.04
   * - -0.34
     - landed
     - 15.305
     - 49.0515
     - yes
     - +1.16
   * - -0.30
     - identification failed
     - nan
     - nan
     - yes
     - -100.00
   * - -0.26
     - not exciting
     - nan
     - nan
     - yes
     - -100.00
   * - -0.22
     - identification failed
     - nan
     - nan
     - yes
     - -100.00
   * - -0.18
     - identification failed
     - nan
     - nan
     - yes
     - -100.00
   * - -0.14
     - landed
     - 14.940
     - 49.0507
     - yes
     - -0.05
   * - -0.10
     - landed
     - 14.987
     - 49.0503
     - yes
     - +2.17
   * - -0.06
     - landed
     - 34.873
     - 49.4278
     - yes
     - +8.00
   * - -0.02
     - landed
     - 14.777
     - 49.0497
     - yes
     - -0.22
   * - +0.02
     - landed
     - 15.052
     - 49.0506
     - yes
     - +0.96
   * - +0.06
     - landed
     - 15.187
     - 49.0499
     - yes
     - +0.52
   * - +0.10
     - landed
     - 15.105
     - 49.0512
     - yes
     - +0.20
   * - +0.14
     - landed
     - 14.938
     - 49.0492
     - yes
     - +0.29
   * - +0.18
     - landed
     - 14.982
     - 49.0516
     - yes
     - +0.55
   * - +0.22
     - landed
     - 14.893
     - 49.0497
     - yes
     - +0.33
   * - +0.26
     - landed
     - 15.326
     - 49.0492
     - yes
     - +0.43
   * - +0.30
     - landed
     - 15.169
     - 49.0498
     - yes
     - +0.82
   * - +0.34
     - landed
     - 15.197
     - 49.0491
     - yes
     - +0.38
   * - +0.38
     - landed
     - 15.012
     - 49.0492
     - yes
     - +0.51
   * - +0.42
     - landed
     - 14.913
     - 49.0497
     - yes
     - +0.23
   * - +0.46
     - identification failed
     - nan
     - nan
     - yes
     - -100.00
   * - +0.50
     - landed
     - 15.125
     - 49.0501
     - yes
     - +0.09
