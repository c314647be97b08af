//! What a strategy decides for one step: the interface between the
//! strategies (`crate::strategy`), which choose it, and the physics that
//! evaluates it (`crate::simulate::step`).

/// What a strategy decided for one step, before the physics is evaluated.
/// Torques are at the source's own shaft (engine crank, machine shaft).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Decision {
    /// Engine gear, 0 = engine not connected to the wheels.
    pub gear_ice: u8,
    /// Machine gear (an even gear), 0 = machine not connected.
    pub gear_em: u8,
    pub ice_on: bool,
    pub ice_speed_rpm: f64,
    /// Brake torque of the engine including what accessories take, N m.
    pub ice_torque_nm: f64,
    pub em_speed_rpm: f64,
    pub em_torque_nm: f64,
    /// The second machine (a power-split's generator MG1, on the sun), rpm;
    /// signed (it turns both ways). 0 without one.
    pub em2_speed_rpm: f64,
    pub em2_torque_nm: f64,
    /// Friction-brake torque at the wheels (>= 0), N m.
    pub friction_brake_torque_nm: f64,
    /// Mesh, clutch-slip and torque-converter losses, kW (>= 0).
    pub drivetrain_loss_kw: f64,
    /// Mechanical accessory power taken from the crank, kW.
    pub accessory_power_kw: f64,
    /// The engine delivers its full-load torque (performance boost).
    pub ice_at_full_load: bool,
    /// False when the demanded wheel torque could not be delivered.
    pub demand_met: bool,
}
