# Body regions of ISO/TS 15066:2016 Annex A (our reading of its Tables A.2 and A.3), the one table
# the bridge (obstacle.body_region), the run summary and the campaign report read.
#   spring_N_per_mm      effective spring constant K of the region (Table A.3)
#   mass_kg              effective mass m_H of the region (Table A.3), used by Annex A's transient
#                        (energy) model: F = v sqrt(mu K), mu = (1/m_H + 1/m_R)^-1
#   quasi_static_N       maximum permissible quasi-static contact force (Table A.2)
#   transient_N          maximum permissible transient contact force: 2 x quasi-static (A.3.2);
#                        null: transient contact is not permitted (the head regions)
#   upper_limb           a region a person's arm offers to this planar robot (the campaign report
#                        matches an obstacle without body_region to the nearest of these)
regions:
  skull_forehead:  {name: "skull/forehead",   spring_N_per_mm: 150, mass_kg: 4.4, quasi_static_N: 130, transient_N: null, upper_limb: false}
  face:            {name: "face",             spring_N_per_mm: 75,  mass_kg: 4.4, quasi_static_N: 65,  transient_N: null, upper_limb: false}
  neck:            {name: "neck",             spring_N_per_mm: 50,  mass_kg: 1.2, quasi_static_N: 150, transient_N: 300,  upper_limb: false}
  back_shoulders:  {name: "back/shoulders",   spring_N_per_mm: 35,  mass_kg: 40,  quasi_static_N: 210, transient_N: 420,  upper_limb: false}
  chest:           {name: "chest",            spring_N_per_mm: 25,  mass_kg: 40,  quasi_static_N: 140, transient_N: 280,  upper_limb: false}
  abdomen:         {name: "abdomen",          spring_N_per_mm: 10,  mass_kg: 40,  quasi_static_N: 110, transient_N: 220,  upper_limb: false}
  pelvis:          {name: "pelvis",           spring_N_per_mm: 25,  mass_kg: 40,  quasi_static_N: 180, transient_N: 360,  upper_limb: false}
  upper_arm:       {name: "upper arm/elbow",  spring_N_per_mm: 30,  mass_kg: 3.0, quasi_static_N: 150, transient_N: 300,  upper_limb: true}
  forearm:         {name: "lower arm/wrist",  spring_N_per_mm: 40,  mass_kg: 2.0, quasi_static_N: 160, transient_N: 320,  upper_limb: true}
  hand:            {name: "hand/fingers",     spring_N_per_mm: 75,  mass_kg: 0.6, quasi_static_N: 140, transient_N: 280,  upper_limb: true}
  thigh:           {name: "thighs/knees",     spring_N_per_mm: 50,  mass_kg: 75,  quasi_static_N: 220, transient_N: 440,  upper_limb: false}
  lower_leg:       {name: "lower legs",       spring_N_per_mm: 60,  mass_kg: 75,  quasi_static_N: 130, transient_N: 260,  upper_limb: false}
