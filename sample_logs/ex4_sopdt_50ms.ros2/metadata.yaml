rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 269950000000
  files:
  - duration:
      nanoseconds: 269950000000
    message_count: 16200
    path: ex4_sopdt_50ms.ros2.db3
    starting_time:
      nanoseconds_since_epoch: 1772697600000000000
  message_count: 16200
  relative_file_paths:
  - ex4_sopdt_50ms.ros2.db3
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1772697600000000000
  storage_identifier: sqlite3
  topics_with_message_count:
  - message_count: 5400
    topic_metadata:
      name: /tic101/op
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/Float64
      type_description_hash: 
        RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
  - message_count: 5400
    topic_metadata:
      name: /tic101/pv
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/Float64
      type_description_hash: 
        RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
  - message_count: 5400
    topic_metadata:
      name: /tic101/sp
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/Float64
      type_description_hash: 
        RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
  version: 9
