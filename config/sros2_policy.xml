<?xml version="1.0" encoding="UTF-8"?>
<!--
  SROS2 access control policy of the quad_smc_nn graph (docs/security.md).

  One enclave per node process. Each process also runs the hidden reader nodes that
  arbitration and the clock reader create (quad_smc_nn/ros/arbitration.py,
  clock_reader.py), so their profiles are in the same enclave. Every node may use its
  own parameter services, /rosout and /parameter_events; the sim asks each command
  publisher's graph.time_mode (a get_parameters request).

  In a full Jazzy install with DDS Security:
    ros2 security create_keystore keystore
    for e in /quad/sim /quad/trajectory /quad/controller /quad/recorder /quad/live_view; do
      ros2 security create_enclave keystore $e; done
    ros2 security create_permission keystore /quad/sim config/sros2_policy.xml  (each enclave)
-->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/quad/sim">
      <profiles>
        <profile ns="/" node="quad_sim_node">
          <topics publish="ALLOW">
            <topic>clock</topic>
            <topic>quad/odom</topic>
            <topic>quad/control_inputs</topic>
            <topic>quad/disturbance</topic>
            <topic>quad/path</topic>
            <topic>quad/markers</topic>
            <topic>diagnostics</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>quad/rotor_command</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <services request="ALLOW">
            <service>smc_nn_controller_node/get_parameters</service>
          </services>
        </profile>
        <profile ns="/" node="quad_sim_node_quad_rotor_command_reader">
          <topics subscribe="ALLOW">
            <topic>quad/rotor_command</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>rosout</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/quad/trajectory">
      <profiles>
        <profile ns="/" node="trajectory_node">
          <topics publish="ALLOW">
            <topic>quad/reference</topic>
            <topic>quad/markers</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>clock</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/quad/controller">
      <profiles>
        <profile ns="/" node="smc_nn_controller_node">
          <topics publish="ALLOW">
            <topic>quad/rotor_command</topic>
            <topic>quad/controller/telemetry</topic>
            <topic>diagnostics</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>clock</topic>
            <topic>quad/odom</topic>
            <topic>quad/reference</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
        <profile ns="/" node="smc_nn_controller_node_quad_reference_reader">
          <topics subscribe="ALLOW">
            <topic>quad/reference</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>rosout</topic>
          </topics>
        </profile>
        <profile ns="/" node="smc_nn_controller_node_clock">
          <topics subscribe="ALLOW">
            <topic>clock</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>rosout</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/quad/recorder">
      <profiles>
        <profile ns="/" node="mcap_recorder_node">
          <topics subscribe="ALLOW">
            <topic>clock</topic>
            <topic>quad/odom</topic>
            <topic>quad/reference</topic>
            <topic>quad/rotor_command</topic>
            <topic>quad/control_inputs</topic>
            <topic>quad/disturbance</topic>
            <topic>quad/controller/telemetry</topic>
            <topic>quad/path</topic>
            <topic>quad/markers</topic>
            <topic>diagnostics</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/quad/live_view">
      <profiles>
        <profile ns="/" node="live_view_node">
          <topics subscribe="ALLOW">
            <topic>clock</topic>
            <topic>quad/odom</topic>
            <topic>quad/reference</topic>
            <topic>quad/rotor_command</topic>
            <topic>quad/control_inputs</topic>
            <topic>quad/disturbance</topic>
            <topic>quad/controller/telemetry</topic>
            <topic>quad/path</topic>
            <topic>quad/markers</topic>
            <topic>diagnostics</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <services request="ALLOW">
            <service>quad_sim_node/list_parameters</service>
            <service>quad_sim_node/get_parameters</service>
            <service>quad_sim_node/set_parameters</service>
            <service>trajectory_node/list_parameters</service>
            <service>trajectory_node/get_parameters</service>
            <service>trajectory_node/set_parameters</service>
            <service>smc_nn_controller_node/list_parameters</service>
            <service>smc_nn_controller_node/get_parameters</service>
            <service>smc_nn_controller_node/set_parameters</service>
            <service>mcap_recorder_node/list_parameters</service>
            <service>mcap_recorder_node/get_parameters</service>
            <service>mcap_recorder_node/set_parameters</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
