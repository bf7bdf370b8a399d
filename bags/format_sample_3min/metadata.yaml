rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 180000000000
  files:
  - duration:
      nanoseconds: 180000000000
    message_count: 2765
    path: format_sample_3min_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1278014385000000000
  message_count: 2765
  relative_file_paths:
  - format_sample_3min_0.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1278014385000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 421
    topic_metadata:
      name: /insgps/gps/ephemeris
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
      type: insgps_msgs/msg/GpsEphemeris
      type_description_hash: 
        RIHS01_c741e53d736d30b934fc2be7c5b1e8aa95050f2cf8e948697b33daada2e99bde
  - message_count: 181
    topic_metadata:
      name: /insgps/gps/remote/observations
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
      type: insgps_msgs/msg/ObservationEpoch
      type_description_hash: 
        RIHS01_c887c8b3ce539f07282f2f756b4820db76e613e8bddabdabc7348cb7e6d36904
  - message_count: 181
    topic_metadata:
      name: /insgps/gps/master/observations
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
      type: insgps_msgs/msg/ObservationEpoch
      type_description_hash: 
        RIHS01_c887c8b3ce539f07282f2f756b4820db76e613e8bddabdabc7348cb7e6d36904
  - message_count: 181
    topic_metadata:
      name: /insgps/gps/heading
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
      type: insgps_msgs/msg/DualAntennaHeading
      type_description_hash: 
        RIHS01_0166643b0906ed32f177e88e3e77b78a7e5de20a4526c6d02a66456fca3c5090
  - message_count: 1801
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
  version: 9
