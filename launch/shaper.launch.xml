<!-- The plant simulator and the shaper, optionally the recorder (see shaper.launch.py). -->
<launch>
  <arg name="namespace" default="" description="namespace of every node"/>
  <arg name="params_file" default="$(find-pkg-share shaper_ros)/config/shaper.yaml"
       description="the shaper's parameters"/>
  <arg name="sim_params_file" default="$(find-pkg-share shaper_ros)/config/plant_simulator.yaml"
       description="the simulator's parameters"/>
  <arg name="rate" default="500.0" description="publish rate of force and joint_states (Hz)"/>
  <arg name="record" default="false" description="also start shaper_recorder"/>
  <arg name="bag" default="" description="the recorder's output directory"/>
  <node pkg="shaper_ros" exec="plant_simulator" namespace="$(var namespace)" output="screen">
    <param from="$(var sim_params_file)"/>
    <param name="publish_rate" value="$(var rate)"/>
  </node>
  <node pkg="shaper_ros" exec="shaper_node" namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param name="publish_rate" value="$(var rate)"/>
  </node>
  <node pkg="shaper_ros" exec="shaper_recorder" namespace="$(var namespace)" output="screen"
        if="$(var record)">
    <param name="output" value="$(var bag)"/>
  </node>
</launch>
