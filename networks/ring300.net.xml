<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13T07:54:59.303145+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="networks/ring-jw6crzpe/ring.nod.xml"/>
        <edge-files value="networks/ring-jw6crzpe/ring.edg.xml"/>
    </input>

    <output>
        <output-file value="networks/ring-jw6crzpe/ring.net.xml"/>
    </output>

    <junctions>
        <no-internal-links value="true"/>
        <no-turnarounds value="true"/>
    </junctions>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="47.75,47.75" convBoundary="0.00,0.00,95.49,95.49" origBoundary="-47.75,-47.75,47.75,47.75" projParameter="!"/>

    <edge id="e0" from="n0" to="n1" priority="-1" length="75.00">
        <lane id="e0_0" index="0" speed="50.00" length="75.00" shape="96.62,48.88 48.88,96.62"/>
    </edge>
    <edge id="e1" from="n1" to="n2" priority="-1" length="75.00">
        <lane id="e1_0" index="0" speed="50.00" length="75.00" shape="46.62,96.62 -1.13,48.88"/>
    </edge>
    <edge id="e2" from="n2" to="n3" priority="-1" length="75.00">
        <lane id="e2_0" index="0" speed="50.00" length="75.00" shape="-1.13,46.62 46.62,-1.13"/>
    </edge>
    <edge id="e3" from="n3" to="n0" priority="-1" length="75.00">
        <lane id="e3_0" index="0" speed="50.00" length="75.00" shape="48.88,-1.13 96.62,46.62"/>
    </edge>

    <junction id="n0" type="priority" x="95.49" y="47.75" incLanes="e3_0" intLanes="" shape="97.75,45.49 95.49,47.75 97.75,50.01 98.76,48.50 98.88,47.75 98.76,47.00 98.38,46.24">
        <request index="0" response="0" foes="0"/>
    </junction>
    <junction id="n1" type="priority" x="47.75" y="95.49" incLanes="e0_0" intLanes="" shape="50.01,97.75 47.75,95.49 45.49,97.75 47.00,98.76 47.75,98.88 48.50,98.76 49.26,98.38">
        <request index="0" response="0" foes="0"/>
    </junction>
    <junction id="n2" type="priority" x="0.00" y="47.75" incLanes="e1_0" intLanes="" shape="-2.26,50.01 0.00,47.75 -2.26,45.49 -3.27,47.00 -3.39,47.75 -3.27,48.50 -2.89,49.26">
        <request index="0" response="0" foes="0"/>
    </junction>
    <junction id="n3" type="priority" x="47.75" y="0.00" incLanes="e2_0" intLanes="" shape="47.75,0.00 50.01,-2.26 48.50,-3.27 47.75,-3.39 47.00,-3.27 46.24,-2.89 45.49,-2.26">
        <request index="0" response="0" foes="0"/>
    </junction>

    <connection from="e0" to="e1" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from="e1" to="e2" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from="e2" to="e3" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from="e3" to="e0" fromLane="0" toLane="0" dir="l" state="M"/>

</net>
