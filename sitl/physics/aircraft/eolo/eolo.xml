<?xml version="1.0"?>
<!--
  Robbe Eolo Pro, 1.3 kg electric helicopter (Bayraktar & Feron).
  JSBSim integrates the rigid-body 6-DOF motion and the ground contact. The rotor
  forces and moments are computed in Python (sitl/rotor.py) every 1 ms step and
  applied through external_reactions in the BODY frame at the centre of gravity.
  Every constant here is derived in docs/model.md.
  Structural frame: x aft, y right, z up, metres, origin at the CG.
-->
<fdm_config name="eolo" version="2.0" release="ALPHA">
  <fileheader>
    <author>gcs/sitl project</author>
    <description>Robbe Eolo Pro small electric helicopter, rotor model external</description>
  </fileheader>

  <metrics>
    <!-- reference area only used by the (empty) aerodynamics section -->
    <wingarea unit="M2">0.594</wingarea>
    <wingspan unit="M">0.870</wingspan>
    <chord unit="M">0.035</chord>
    <location name="AERORP" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <location name="EYEPOINT" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <location name="VRP" unit="M"><x>0</x><y>0</y><z>0</z></location>
  </metrics>

  <mass_balance>
    <!-- X-Cell 60 inertia (Gavrilets et al.) scaled by m*R^2 (R: rotor radius), see docs/model.md -->
    <ixx unit="KG*M2">0.0090</ixx>
    <iyy unit="KG*M2">0.0170</iyy>
    <izz unit="KG*M2">0.0140</izz>
    <ixy unit="KG*M2">0</ixy>
    <ixz unit="KG*M2">0</ixz>
    <iyz unit="KG*M2">0</iyz>
    <emptywt unit="KG">1.3</emptywt>
    <location name="CG" unit="M"><x>0</x><y>0</y><z>0</z></location>
  </mass_balance>

  <ground_reactions>
    <!-- skid ends: 0.30 m long, 0.18 m track, 0.16 m below the CG -->
    <contact type="STRUCTURE" name="SKID_LF">
      <location unit="M"><x>-0.15</x><y>-0.09</y><z>-0.16</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="SKID_RF">
      <location unit="M"><x>-0.15</x><y>0.09</y><z>-0.16</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="SKID_LA">
      <location unit="M"><x>0.15</x><y>-0.09</y><z>-0.16</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="SKID_RA">
      <location unit="M"><x>0.15</x><y>0.09</y><z>-0.16</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <!-- structure points: rotor head, rotor disc edge, tail boom end, so an upset vehicle cannot fall through -->
    <contact type="STRUCTURE" name="ROTOR_HEAD">
      <location unit="M"><x>0</x><y>0</y><z>0.096</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="ROTOR_FWD">
      <location unit="M"><x>-0.435</x><y>0</y><z>0.096</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="ROTOR_AFT">
      <location unit="M"><x>0.435</x><y>0</y><z>0.096</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="ROTOR_LEFT">
      <location unit="M"><x>0</x><y>-0.435</y><z>0.096</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="ROTOR_RIGHT">
      <location unit="M"><x>0</x><y>0.435</y><z>0.096</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="TAIL">
      <location unit="M"><x>0.55</x><y>0</y><z>0.0</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
  </ground_reactions>

  <external_reactions>
    <!-- body-axis force and moment components at the CG, set every step by sitl/fdm.py (lbf, lbf*ft) -->
    <force name="fx" frame="BODY" unit="LBS">
      <location unit="M"><x>0</x><y>0</y><z>0</z></location>
      <direction><x>1</x><y>0</y><z>0</z></direction>
    </force>
    <force name="fy" frame="BODY" unit="LBS">
      <location unit="M"><x>0</x><y>0</y><z>0</z></location>
      <direction><x>0</x><y>1</y><z>0</z></direction>
    </force>
    <force name="fz" frame="BODY" unit="LBS">
      <location unit="M"><x>0</x><y>0</y><z>0</z></location>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </force>
    <moment name="mx" frame="BODY" unit="LBSFT">
      <direction><x>1</x><y>0</y><z>0</z></direction>
    </moment>
    <moment name="my" frame="BODY" unit="LBSFT">
      <direction><x>0</x><y>1</y><z>0</z></direction>
    </moment>
    <moment name="mz" frame="BODY" unit="LBSFT">
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
  </external_reactions>

  <propulsion/>
  <!-- fuselage drag is part of the Python rotor model; the axes are declared so JSBSim knows the frame -->
  <aerodynamics>
    <axis name="DRAG"/><axis name="SIDE"/><axis name="LIFT"/>
    <axis name="ROLL"/><axis name="PITCH"/><axis name="YAW"/>
  </aerodynamics>
</fdm_config>
