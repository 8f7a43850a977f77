<?xml version="1.0" encoding="UTF-8" ?>
<!-- The Fast DDS participant profile of every flywheel_hybrid process (flywheel_hybrid.ros.dds_profile).
     Used only when neither FASTDDS_DEFAULT_PROFILES_FILE nor FASTRTPS_DEFAULT_PROFILES_FILE is set;
     rmw_fastrtps applies its own settings (discovery range, domain) on top of it.

     fastdds.type_propagation disabled: no XTypes type lookup service (threads dds.tls.request and
     dds.tls.replies, and one async writer). ROS 2 does not use it: rmw_fastrtps matches endpoints by
     type name and carries the ROS type hash in the endpoints' user data. A CI-style run of this
     package saw a node die at start-up of a general protection fault in dds.tls.replies
     (libfastdds 3.2); without the service that thread does not exist. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="flywheel_hybrid" is_default_profile="true">
      <rtps>
        <propertiesPolicy>
          <properties>
            <property>
              <name>fastdds.type_propagation</name>
              <value>disabled</value>
            </property>
          </properties>
        </propertiesPolicy>
      </rtps>
    </participant>
  </profiles>
</dds>
