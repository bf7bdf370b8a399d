rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 145027378173
  files:
  - duration:
      nanoseconds: 145027378173
    message_count: 11107
    path: bag_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797729297274860518
  message_count: 11107
  relative_file_paths:
  - bag_0.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1797729297274860518
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 724
    topic_metadata:
      name: /diagnostics
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 50
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: diagnostic_msgs/msg/DiagnosticArray
      type_description_hash: 
        RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e
  - message_count: 8
    topic_metadata:
      name: /insgps/gps/ephemeris
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 64
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: insgps_msgs/msg/GpsEphemeris
      type_description_hash: 
        RIHS01_c741e53d736d30b934fc2be7c5b1e8aa95050f2cf8e948697b33daada2e99bde
  - message_count: 153
    topic_metadata:
      name: /insgps/gps/heading
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 50
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: insgps_msgs/msg/DualAntennaHeading
      type_description_hash: 
        RIHS01_0166643b0906ed32f177e88e3e77b78a7e5de20a4526c6d02a66456fca3c5090
  - message_count: 153
    topic_metadata:
      name: /insgps/gps/remote/fix
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 50
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/NavSatFix
      type_description_hash: 
        RIHS01_62223ab3fe210a15976021da7afddc9e200dc9ec75231c1b6a557fc598a65404
  - message_count: 153
    topic_metadata:
      name: /insgps/gps/remote/observations
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 50
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: insgps_msgs/msg/ObservationEpoch
      type_description_hash: 
        RIHS01_c887c8b3ce539f07282f2f756b4820db76e613e8bddabdabc7348cb7e6d36904
  - message_count: 153
    topic_metadata:
      name: /insgps/gps/master/observations
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 50
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: insgps_msgs/msg/ObservationEpoch
      type_description_hash: 
        RIHS01_c887c8b3ce539f07282f2f756b4820db76e613e8bddabdabc7348cb7e6d36904
  - message_count: 145
    topic_metadata:
      name: /insgps/time/clock_model
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 50
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: insgps_msgs/msg/ClockModel
      type_description_hash: 
        RIHS01_96d7ee5b82c340494b4a7398c5c6d1b6e5d5ede041a3e1929849bb7829ddcc4b
  - message_count: 110
    topic_metadata:
      name: /insgps/time/reference
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 50
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/TimeReference
      type_description_hash: 
        RIHS01_dd66e84cf40bbb5d5a40472e6ecf2675a031334d4c426abdb2ad41801a8efc99
  - message_count: 9218
    topic_metadata:
      name: /insgps/imu/raw
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: insgps_msgs/msg/RawImuBlock
      type_description_hash: 
        RIHS01_e9e477bacbf1c58b76e170d14003a53393de9a1b4d7d554dfb80c24bdced95b4
  - message_count: 145
    topic_metadata:
      name: /insgps/ekf/correction
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 1000
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: insgps_msgs/msg/FilterCorrection
      type_description_hash: 
        RIHS01_4b8c2604ab002d76aba344a4f2f33f1484fefca0994a731d4438e6c46a0da0f3
  - message_count: 145
    topic_metadata:
      name: /insgps/fix
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 1000
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/NavSatFix
      type_description_hash: 
        RIHS01_62223ab3fe210a15976021da7afddc9e200dc9ec75231c1b6a557fc598a65404
  version: 9
