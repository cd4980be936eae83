"""ROS transport below the pipeline: the ROS 1 client (a supervised rospy child process),
sensor_msgs image conversion, and ROS 1/2 bags read and written without a ROS install."""
