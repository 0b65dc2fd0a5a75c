<!-- occbench's kitchen tabletop: LIBERO's layout (table 1.0 x 1.2 m, top at z 0.90),
     built to render fast on a CPU: flat colours, no reflectance, no textures,
     no shadow-casting lights (the builder also turns multisampling off). -->
<mujoco model="occbench_kitchen_table">
  <asset>
    <material name="floor_mat" rgba="0.62 0.60 0.57 1" reflectance="0" specular="0" shininess="0"/>
    <material name="wall_mat" rgba="0.86 0.85 0.82 1" reflectance="0" specular="0" shininess="0"/>
    <material name="table_mat" rgba="0.78 0.70 0.58 1" reflectance="0" specular="0.1" shininess="0.1"/>
    <material name="leg_mat" rgba="0.35 0.33 0.31 1" reflectance="0" specular="0.1" shininess="0.1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" pos="0 0 0" size="3 3 0.125" material="floor_mat" group="1" condim="3"/>
    <geom name="wall_rear" type="box" pos="-1.6 0 1.5" size="0.01 3 1.5" material="wall_mat" group="1" contype="0" conaffinity="0"/>
    <geom name="wall_left" type="box" pos="0 2.2 1.5" size="3 0.01 1.5" material="wall_mat" group="1" contype="0" conaffinity="0"/>
    <geom name="wall_right" type="box" pos="0 -2.2 1.5" size="3 0.01 1.5" material="wall_mat" group="1" contype="0" conaffinity="0"/>
    <body name="kitchen_table" pos="0 0 0.875">
      <geom name="kitchen_table_top" type="box" size="0.5 0.6 0.025" material="table_mat" group="1" friction="1 0.005 0.0001"/>
      <geom name="kitchen_table_leg1" type="cylinder" pos="0.42 0.52 -0.4375" size="0.025 0.4375" material="leg_mat" group="1" contype="0" conaffinity="0"/>
      <geom name="kitchen_table_leg2" type="cylinder" pos="-0.42 0.52 -0.4375" size="0.025 0.4375" material="leg_mat" group="1" contype="0" conaffinity="0"/>
      <geom name="kitchen_table_leg3" type="cylinder" pos="0.42 -0.52 -0.4375" size="0.025 0.4375" material="leg_mat" group="1" contype="0" conaffinity="0"/>
      <geom name="kitchen_table_leg4" type="cylinder" pos="-0.42 -0.52 -0.4375" size="0.025 0.4375" material="leg_mat" group="1" contype="0" conaffinity="0"/>
      <site name="kitchen_table_top_site" pos="0 0 0.025" size="0.001" rgba="0 0 0 0"/>
    </body>
    <light name="key_light" directional="true" pos="0.5 0.5 3" dir="-0.2 -0.2 -1" diffuse="0.55 0.55 0.55" specular="0.1 0.1 0.1" castshadow="false"/>
    <light name="fill_light" directional="true" pos="-0.5 -0.5 3" dir="0.3 0.3 -1" diffuse="0.30 0.30 0.30" specular="0 0 0" castshadow="false"/>
  </worldbody>
</mujoco>
