<?xml version="1.0"?>
<!-- The fleet's MAVLink dialect: the paper's compact state message, carried between peers.
     Id 50100 lies outside common.xml's ranges. Generated into Python with pymavlink's mavgen
     on first import (fleet.mavlink.dialect). -->
<mavlink>
  <version>1</version>
  <dialect>0</dialect>
  <enums>
    <enum name="FLEET_MISSION_STATE">
      <description>Mission state of a drone as the fleet sees it.</description>
      <entry value="0" name="FLEET_MISSION_STATE_NO_WORKER"><description>The peer daemon runs but no worker is attached.</description></entry>
      <entry value="1" name="FLEET_MISSION_STATE_IDLE"><description>Worker attached, on the ground, not flying.</description></entry>
      <entry value="2" name="FLEET_MISSION_STATE_TAKEOFF"><description>Taking off and going to the start point.</description></entry>
      <entry value="3" name="FLEET_MISSION_STATE_SEARCH"><description>Searching for objects along the coverage path.</description></entry>
      <entry value="4" name="FLEET_MISSION_STATE_PICKING"><description>Descending on an object to pick it.</description></entry>
      <entry value="5" name="FLEET_MISSION_STATE_GO_TO_DROP"><description>Carrying an object to the waiting spot.</description></entry>
      <entry value="6" name="FLEET_MISSION_STATE_WAITING_TO_DROP"><description>Waiting for the drop-zone lease.</description></entry>
      <entry value="7" name="FLEET_MISSION_STATE_DROP"><description>Inside the drop zone, dropping.</description></entry>
      <entry value="8" name="FLEET_MISSION_STATE_GO_HOME"><description>Going home and landing.</description></entry>
      <entry value="9" name="FLEET_MISSION_STATE_LANDED"><description>Mission over, landed.</description></entry>
      <entry value="10" name="FLEET_MISSION_STATE_HOLD"><description>Holding position (operator, offboard loss).</description></entry>
      <entry value="11" name="FLEET_MISSION_STATE_ABORT"><description>Mission aborted.</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="50100" name="FLEET_STATE">
      <description>Compact state of one drone (the RISCuer paper's custom message), 14 bytes.</description>
      <field type="uint8_t" name="uav_id">Drone id in the fleet roster.</field>
      <field type="uint8_t" name="state" enum="FLEET_MISSION_STATE">Mission state.</field>
      <field type="int32_t" name="lat" units="degE7">Latitude, INT32_MAX if unknown.</field>
      <field type="int32_t" name="lon" units="degE7">Longitude, INT32_MAX if unknown.</field>
      <field type="int32_t" name="alt" units="mm">Altitude above mean sea level, INT32_MAX if unknown.</field>
    </message>
  </messages>
</mavlink>
