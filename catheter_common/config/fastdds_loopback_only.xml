<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of the default "this machine only" discovery (see README, Security):
     UDP on the loopback interface only. ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST alone
     only stops announcing to other hosts: a participant still answers a peer elsewhere
     that names this host's address in its ROS_STATIC_PEERS. With this profile no socket
     of the node listens on, or sends from, another interface. catheter_common.entry.run() applies it
     unless the user chose a discovery range, static peers or a profile of their own. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>catheter_loopback_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="catheter_loopback_only" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>catheter_loopback_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
