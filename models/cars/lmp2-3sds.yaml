# Bailey Cars LMP2, three spring-and-damper suspension (3 SDS): third (heave) spring/damper and ARB per axle.
# Every number cites the dissertation (Berman 2016) or docs/assumptions.md ("A:" entries).
name: lmp2-3sds
variant: 3sds
chassis:
  mass_kg: 960.0                  # Table 2.1 / A.4
  ixx_kg_mm2: 2.0e8               # Table 2.1 / A.4 (roll)
  iyy_kg_mm2: 5.0e8               # Table 2.1 / A.4 (pitch)
  izz_kg_mm2: 6.0e8               # Table 2.1 / A.4 (yaw)
  cog_behind_front_axle_m: 1.595  # A: chassis CoG, 45 % front static weight
  cog_height_m: 0.300             # A: chassis CoG height above the ground at design ride
front:
  hardpoints: front               # Table A.1 (models/hardpoints/front.yaml)
  wheel_mass_kg: 12.0             # Table 2.1 / A.4
  wheel_spin_inertia_kg_m2: 0.89  # A: 680 mm wheel+tyre, Table 2.1's 0.035 is not physical
  wheel_diametral_inertia_kg_m2: 0.50  # A: as above
  spring_N_per_mm: 115.0          # section 2.2 (Eibach)
  damper_scale: 1.0               # section 5.2 DOE factor, nominal 1
  damper:                         # A: digitised from the shape of Figure 2.1
    velocity_mm_per_s: [-300, -200, -150, -100, -50, -25, 0, 25, 50, 100, 150, 200, 300]
    force_N: [-3000, -2600, -2350, -2000, -1400, -850, 0, 700, 1150, 1600, 1900, 2150, 2700]
  third_spring_N_per_mm: 145.0    # section 5.3
  third_damper_Ns_per_mm: 10.0    # section 5.3
  arb_Nm_per_deg: 60.0            # section 5.3 (original design value)
  arb_rate_basis: roll              # A: Nm per deg of axle roll (reproduces Table 5.9)
  static_camber_deg: -2.0         # A: typical LMP2 front static camber
  static_toe_deg: 0.0             # A: zero static toe
rear:
  hardpoints: rear                # Table A.2 (models/hardpoints/rear.yaml)
  wheel_mass_kg: 15.0             # Table 2.1 / A.4
  wheel_spin_inertia_kg_m2: 1.11  # A: as front, scaled by mass
  wheel_diametral_inertia_kg_m2: 0.62
  spring_N_per_mm: 145.0          # section 2.2 (Eibach)
  damper_scale: 1.0
  damper:                         # A: digitised from the shape of Figure 2.1
    velocity_mm_per_s: [-300, -200, -150, -100, -50, -25, 0, 25, 50, 100, 150, 200, 300]
    force_N: [-3000, -2700, -2450, -2100, -1500, -900, 0, 750, 1250, 1750, 2050, 2300, 2900]
  third_spring_N_per_mm: 115.0    # section 5.3
  third_damper_Ns_per_mm: 10.0    # section 5.3
  arb_Nm_per_deg: 60.0            # section 5.3
  arb_rate_basis: roll              # A: Nm per deg of axle roll (reproduces Table 5.9)
  static_camber_deg: -1.5         # A: typical LMP2 rear static camber
  static_toe_deg: 0.0
tyre:
  property_file: modified         # Table 3.5 (models/tyres/lmp2-modified.tir)
