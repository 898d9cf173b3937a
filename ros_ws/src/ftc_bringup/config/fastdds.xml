<?xml version="1.0" encoding="UTF-8"?>
<!-- The Fast DDS participant profile of the FTC graph (ftc_bringup.runner.graph_env): discovery
     that survives a restarted node.
     - 20 initial announcements 100 ms apart (5 by default): a participant that starts while
       the others are busy is still found at once, not at the next periodic announcement
       (a restarted controller got no samples for 2 s without this);
     - periodic announcements every second (3 s by default) and a participant lease of 5 s
       (20 s by default): a SIGKILLed node's endpoints are unmatched within 5 s;
     - reliable writers heartbeat every 100 ms (3 s by default): after a link outage shorter
       than the lease, a reader delivers nothing newer until what it missed is resent, which
       starts at the writer's next heartbeat (samples came back 1.0 s after a 2 s cut of the
       two-host link with the default). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="ftc_graph" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period><sec>0</sec><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
          <leaseDuration><sec>5</sec></leaseDuration>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="ftc_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
