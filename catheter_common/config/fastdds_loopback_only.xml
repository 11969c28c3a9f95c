<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of the default "this machine only" discovery (see README, Security):
     UDP on the loopback interface only, no shared memory. catheter_common.discovery applies
     it, with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT so that the profile alone decides,
     unless the user chose static peers, a wider range or a profile of their own.
     - rmw_fastrtps's LOCALHOST alone still answers a peer elsewhere that names this host's
       address in its ROS_STATIC_PEERS; here no socket listens on another interface.
     - rmw_fastrtps's LOCALHOST adds shared memory, whose publish() waits while it opens the
       port of a peer that just started or died (0.3-2 s measured, long enough to trip the
       servos' Bus Watchdog).
     - Discovery is unicast to 127.0.0.1 (the loopback interface has no multicast): the
       participants of one domain are found at the ports of participant ids 0 to
       maxInitialPeersRange - 1, as rmw_fastrtps's LOCALHOST does. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>catheter_loopback_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="catheter_loopback_only" is_default_profile="true">
      <rtps>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <userTransports>
          <transport_id>catheter_loopback_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
