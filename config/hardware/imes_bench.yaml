# The IMES bench's EtherCAT bus as the master expects to find it (docs/ethercat.md).
# Identities and PDO layouts: the authors' EtherLab slave configurations (Kollmorgen S300/S700 in
# current control, the EasyCAT IMU: entry types and order). Bus positions, drive scaling, the IMU's
# axis order, units and signs and its delay are not published: the values marked BENCH are
# placeholders to be confirmed on the bench (reflex-ethercat-check for the positions; drive
# parameters; a static gravity check and a delay measurement for the IMU) before the first enable.
bus:
  interface: eth1          # the EtherCAT port of the real-time PC (BENCH)
  cycle_time_ms: 1.0       # the paper's 1 kHz
  watchdog_ms: 10.0        # no valid exchange this long -> quick stop (= the robot-side watchdog)
  max_lost_frames: 3       # frames lost in a row (none came back) -> the bridge stops the drives

drives:                    # one per active joint, joint = chain index 0..2
  - name: drive1
    joint: 0
    position: 1            # 1-based position on the bus (BENCH)
    vendor_id: 0x6A        # Kollmorgen (106)
    product_code: 0x03000600   # "S300/S400/S600/S700"
    rx_pdo:                # outputs, master -> drive
      index: 0x1703
      sync_manager: 2
      entries:
        - {index: 0x6074, subindex: 0, bits: 16}   # current/torque setpoint, per mille of rated
        - {index: 0x6040, subindex: 0, bits: 16}   # controlword
    tx_pdo:                # inputs, drive -> master
      index: 0x1B03
      sync_manager: 3
      entries:
        - {index: 0x6064, subindex: 0, bits: 32}   # position actual, increments
        - {index: 0x6077, subindex: 0, bits: 16}   # current/torque actual, per mille of rated
        - {index: 0x6041, subindex: 0, bits: 16}   # statusword
    scaling:
      rated_current_A: 3.0         # BENCH: the drive's rated current (per mille reference)
      torque_constant_NmpA: 1.0    # BENCH: motor torque constant
      gear_ratio: 1.0              # BENCH: motor turns per joint turn
      increments_per_rev: 1048576  # 2^20 per motor turn (the drive's position resolution; BENCH)
      sign: 1                      # BENCH: joint direction against the motor's
      position_offset_rad: 0.0     # BENCH: joint angle at increment 0 (homing)
    limits:
      torque_Nm: 40.0              # = controller.max_torque_Nm of the simulated bench
      speed_radps: 10.0
  - name: drive2
    joint: 1
    position: 2            # (BENCH)
    vendor_id: 0x6A        # Kollmorgen (106)
    product_code: 0x03000600   # "S300/S400/S600/S700"
    rx_pdo:                # outputs, master -> drive
      index: 0x1703
      sync_manager: 2
      entries:
        - {index: 0x6074, subindex: 0, bits: 16}   # current/torque setpoint, per mille of rated
        - {index: 0x6040, subindex: 0, bits: 16}   # controlword
    tx_pdo:                # inputs, drive -> master
      index: 0x1B03
      sync_manager: 3
      entries:
        - {index: 0x6064, subindex: 0, bits: 32}   # position actual, increments
        - {index: 0x6077, subindex: 0, bits: 16}   # current/torque actual, per mille of rated
        - {index: 0x6041, subindex: 0, bits: 16}   # statusword
    scaling:
      rated_current_A: 3.0         # BENCH: the drive's rated current (per mille reference)
      torque_constant_NmpA: 1.0    # BENCH: motor torque constant
      gear_ratio: 1.0              # BENCH: motor turns per joint turn
      increments_per_rev: 1048576  # 2^20 per motor turn (the drive's position resolution; BENCH)
      sign: 1                      # BENCH: joint direction against the motor's
      position_offset_rad: 0.0     # BENCH: joint angle at increment 0 (homing)
    limits:
      torque_Nm: 40.0              # = controller.max_torque_Nm of the simulated bench
      speed_radps: 10.0
  - name: drive3
    joint: 2
    position: 3            # (BENCH)
    vendor_id: 0x6A        # Kollmorgen (106)
    product_code: 0x03000600   # "S300/S400/S600/S700"
    rx_pdo:                # outputs, master -> drive
      index: 0x1703
      sync_manager: 2
      entries:
        - {index: 0x6074, subindex: 0, bits: 16}   # current/torque setpoint, per mille of rated
        - {index: 0x6040, subindex: 0, bits: 16}   # controlword
    tx_pdo:                # inputs, drive -> master
      index: 0x1B03
      sync_manager: 3
      entries:
        - {index: 0x6064, subindex: 0, bits: 32}   # position actual, increments
        - {index: 0x6077, subindex: 0, bits: 16}   # current/torque actual, per mille of rated
        - {index: 0x6041, subindex: 0, bits: 16}   # statusword
    scaling:
      rated_current_A: 3.0         # BENCH: the drive's rated current (per mille reference)
      torque_constant_NmpA: 1.0    # BENCH: motor torque constant
      gear_ratio: 1.0              # BENCH: motor turns per joint turn
      increments_per_rev: 1048576  # 2^20 per motor turn (the drive's position resolution; BENCH)
      sign: 1                      # BENCH: joint direction against the motor's
      position_offset_rad: 0.0     # BENCH: joint angle at increment 0 (homing)
    limits:
      torque_Nm: 40.0              # = controller.max_torque_Nm of the simulated bench
      speed_radps: 10.0

imu:
  name: imu
  position: 4              # BENCH
  vendor_id: 1946
  product_code: 0x1234ABCD # "imu to ethercat"
  tx_pdo:                  # inputs on sync manager 1; the IMU has no outputs
    index: 0x1A00
    sync_manager: 1
    entries:
      - {index: 0x0006, subindex: 1, bits: 32, type: float32}
      - {index: 0x0006, subindex: 2, bits: 32, type: float32}
      - {index: 0x0006, subindex: 3, bits: 32, type: float32}
      - {index: 0x0006, subindex: 4, bits: 32, type: float32}
      - {index: 0x0006, subindex: 5, bits: 32, type: float32}
      - {index: 0x0006, subindex: 6, bits: 32, type: float32}
      - {index: 0x0006, subindex: 7, bits: 32, type: uint32}
  # entries 1-3 accelerations, 4-6 angular rates (float32), 7 the sample counter (uint32): the
  # authors' EtherLab port types; the axis order within each triple is BENCH
  entry_roles: [acc_x, acc_y, acc_z, gyro_x, gyro_y, gyro_z, counter]
  acc_unit: m/s2           # m/s2 | g (BENCH)
  gyro_unit: rad/s         # rad/s | deg/s (BENCH)
  acc_axis: [1, 2, 3]      # sensor frame S: platform-side axis i = sign * sensor axis (BENCH)
  gyro_axis: [1, 2, 3]
  counter_stall_cycles: 10 # counter unchanged this many cycles -> IMU fault
  delay_ms: 3              # the board's transport delay, whole cycles (the paper: 3-4 ms; BENCH: measure it)
