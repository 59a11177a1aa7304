//! [`SimConfig::validate`]: every key range-checked, in named steps; the bounds keep every loop
//! and grid the config sizes finite (docs/reliability.md).
use super::*;

impl SimConfig {
    /// Check every value; errors name the key.
    pub fn validate(&self) -> Result<(), SimError> {
        self.validate_world()?;
        self.validate_laser()?;
        self.validate_map()?;
        self.validate_furniture()?;
        self.validate_errors()?;
        self.validate_engine()?;
        Ok(())
    }

    /// The grid, the robot and its start.
    fn validate_world(&self) -> Result<(), SimError> {
        positive("resolution_m", self.resolution_m)?;
        within("resolution_m", self.resolution_m, 1e-4, 1.0)?;
        within("robot.substep_m", self.robot.substep_m, 1e-4, 10.0)?;
        within("robot.substep_deg", self.robot.substep_deg, 1e-3, 360.0)?;
        within("robot.step_m", self.robot.step_m, 0.0, 100.0)?;
        within("robot.radius_m", self.robot.radius_m, 0.0, 100.0)?;
        if self.robot.step_m / self.robot.substep_m > 1e5
            || self.robot.turn_deg / self.robot.substep_deg > 1e5
        {
            return Err(SimError::config(
                "robot.substep_m/substep_deg",
                format!(
                    "more than 100000 sub-steps per action (step {} m / {} m, turn {}° / {}°)",
                    self.robot.step_m,
                    self.robot.substep_m,
                    self.robot.turn_deg,
                    self.robot.substep_deg
                ),
            ));
        }
        if self.max_cells > ogm::MAX_CELLS as u64 {
            return Err(SimError::config(
                "max_cells",
                format!(
                    "expected at most 2^28 = {}, got {}",
                    ogm::MAX_CELLS,
                    self.max_cells
                ),
            ));
        }
        if self.engine == Engine::Pseudoslam {
            let m2p = 1.0 / self.resolution_m;
            if (m2p - m2p.round()).abs() > 1e-6 {
                return Err(SimError::config(
                    "resolution_m",
                    format!(
                        "engine pseudoslam needs a whole number of pixels per metre (1/resolution), got {m2p}"
                    ),
                ));
            }
        }
        non_negative("margin_m", self.margin_m)?;
        if self.max_cells == 0 {
            return Err(SimError::config(
                "max_cells",
                "expected a positive cell count".into(),
            ));
        }
        positive("robot.radius_m", self.robot.radius_m)?;
        non_negative("robot.step_m", self.robot.step_m)?;
        non_negative("robot.turn_deg", self.robot.turn_deg)?;
        if self.robot.turn_deg > 360.0 {
            return Err(SimError::config(
                "robot.turn_deg",
                format!("expected at most 360, got {}", self.robot.turn_deg),
            ));
        }
        positive("robot.substep_m", self.robot.substep_m)?;
        positive("robot.substep_deg", self.robot.substep_deg)?;
        non_negative("start.clearance_m", self.start.clearance_m)?;
        for (k, v) in [
            ("start.x_m", self.start.x_m),
            ("start.y_m", self.start.y_m),
            ("start.yaw_deg", self.start.yaw_deg),
        ] {
            if !v.is_finite() {
                return Err(SimError::config(
                    k,
                    format!("expected a finite number, got {v}"),
                ));
            }
        }
        Ok(())
    }

    /// The laser.
    fn validate_laser(&self) -> Result<(), SimError> {
        positive("laser.range_m", self.laser.range_m)?;
        positive("laser.fov_deg", self.laser.fov_deg)?;
        if self.laser.fov_deg > 360.0 {
            return Err(SimError::config(
                "laser.fov_deg",
                format!(
                    "expected a field of view of at most 360 degrees, got {}",
                    self.laser.fov_deg
                ),
            ));
        }
        positive("laser.resolution_deg", self.laser.resolution_deg)?;
        if self.laser.fov_deg / self.laser.resolution_deg > 100_000.0 {
            return Err(SimError::config(
                "laser.resolution_deg",
                "more than 100000 beams per scan".into(),
            ));
        }
        if self.laser.range_m / self.resolution_m > 100_000.0 {
            return Err(SimError::config(
                "laser.range_m",
                "range exceeds 100000 cells".into(),
            ));
        }
        Ok(())
    }

    /// The log-odds map update.
    fn validate_map(&self) -> Result<(), SimError> {
        let m = &self.map;
        for (k, v) in [
            ("map.p_hit", m.p_hit),
            ("map.p_miss", m.p_miss),
            ("map.p_min", m.p_min),
            ("map.p_max", m.p_max),
        ] {
            if !(v > 0.0 && v < 1.0) {
                return Err(SimError::config(
                    k,
                    format!("expected a probability in (0, 1), got {v}"),
                ));
            }
        }
        if m.p_hit <= 0.5 {
            return Err(SimError::config(
                "map.p_hit",
                format!("expected > 0.5 (a hit raises occupancy), got {}", m.p_hit),
            ));
        }
        if m.p_miss >= 0.5 {
            return Err(SimError::config(
                "map.p_miss",
                format!("expected < 0.5 (a miss lowers occupancy), got {}", m.p_miss),
            ));
        }
        if !(m.p_min < 0.5 && m.p_max > 0.5) {
            return Err(SimError::config(
                "map.p_min",
                "expected p_min < 0.5 < p_max".into(),
            ));
        }
        if !(m.free_threshold > 0.0
            && m.free_threshold <= m.occupied_threshold
            && m.occupied_threshold < 1.0)
        {
            return Err(SimError::config(
                "map.free_threshold",
                format!(
                    "expected 0 < free_threshold <= occupied_threshold < 1, got {} / {}",
                    m.free_threshold, m.occupied_threshold
                ),
            ));
        }
        Ok(())
    }

    /// Furniture and clutter counts and sizes.
    fn validate_furniture(&self) -> Result<(), SimError> {
        let f = &self.furniture;
        if f.count > 0 {
            positive("furniture.min_size_m", f.min_size_m)?;
            if f.max_size_m < f.min_size_m || !f.max_size_m.is_finite() {
                return Err(SimError::config(
                    "furniture.max_size_m",
                    format!("expected >= min_size_m, got {}", f.max_size_m),
                ));
            }
        }
        non_negative("furniture.clearance_m", f.clearance_m)?;
        // Each piece takes up to 200 placement tries: the counts bound the world's build time.
        for (key, n) in [
            ("furniture.count", f.count),
            ("furniture.clutter.chairs", f.clutter.chairs),
            ("furniture.clutter.tables", f.clutter.tables),
            ("furniture.clutter.shelves", f.clutter.shelves),
        ] {
            if n > MAX_PIECES {
                return Err(SimError::config(
                    key,
                    format!("expected at most {MAX_PIECES} pieces per world, got {n}"),
                ));
            }
        }
        Ok(())
    }

    /// Every error model's severity and ranges.
    fn validate_errors(&self) -> Result<(), SimError> {
        let e = &self.errors;
        non_negative("errors.sensor_noise.severity", e.sensor_noise.severity)?;
        e.sensor_noise
            .range_sigma_m
            .check("errors.sensor_noise.range_sigma_m", 0.0, 10.0)?;
        e.sensor_noise
            .spurious_prob
            .check("errors.sensor_noise.spurious_prob", 0.0, 1.0)?;
        e.sensor_noise
            .dropout_prob
            .check("errors.sensor_noise.dropout_prob", 0.0, 1.0)?;
        non_negative("errors.odometry.severity", e.odometry.severity)?;
        e.odometry
            .scale_error
            .check("errors.odometry.scale_error", -0.5, 0.5)?;
        e.odometry.trans_sigma_per_sqrt_m.check(
            "errors.odometry.trans_sigma_per_sqrt_m",
            0.0,
            1.0,
        )?;
        e.odometry.rot_sigma_deg_per_sqrt_rad.check(
            "errors.odometry.rot_sigma_deg_per_sqrt_rad",
            0.0,
            90.0,
        )?;
        e.odometry.rot_sigma_deg_per_sqrt_m.check(
            "errors.odometry.rot_sigma_deg_per_sqrt_m",
            0.0,
            90.0,
        )?;
        non_negative("errors.heading.severity", e.heading.severity)?;
        e.heading
            .drift_deg_per_m
            .check("errors.heading.drift_deg_per_m", -90.0, 90.0)?;
        e.heading
            .jump_prob
            .check("errors.heading.jump_prob", 0.0, 1.0)?;
        e.heading
            .jump_deg
            .check("errors.heading.jump_deg", 0.0, 180.0)?;
        non_negative("errors.glass.severity", e.glass.severity)?;
        e.glass
            .wall_fraction
            .check("errors.glass.wall_fraction", 0.0, 1.0)?;
        e.glass
            .pass_prob
            .check("errors.glass.pass_prob", 0.0, 1.0)?;
        non_negative("errors.glass.min_length_m", e.glass.min_length_m)?;
        if !(0.0..=90.0).contains(&e.glass.max_incidence_deg) {
            return Err(SimError::config(
                "errors.glass.max_incidence_deg",
                format!("expected 0..=90, got {}", e.glass.max_incidence_deg),
            ));
        }
        e.glass.doors.check("errors.glass.doors", 0.0, 100.0)?;
        if !e.glass.doors.is_zero() && out_of(e.glass.door_width_m, 5.0) {
            return Err(SimError::config(
                "errors.glass.door_width_m",
                format!("expected 0 < width <= 5 m, got {}", e.glass.door_width_m),
            ));
        }
        non_negative("errors.people.severity", e.people.severity)?;
        e.people.count.check("errors.people.count", 0.0, 100.0)?;
        e.people
            .speed_mps
            .check("errors.people.speed_mps", 0.0, 5.0)?;
        if !e.people.count.is_zero() && out_of(e.people.radius_m, 1.0) {
            return Err(SimError::config(
                "errors.people.radius_m",
                format!("expected 0 < radius <= 1 m, got {}", e.people.radius_m),
            ));
        }
        non_negative("errors.pseudoslam.severity", e.pseudoslam.severity)?;
        e.pseudoslam
            .noise_sigma_px
            .check("errors.pseudoslam.noise_sigma_px", 0.0, 100.0)?;
        e.pseudoslam.registration_linear_px.check(
            "errors.pseudoslam.registration_linear_px",
            0.0,
            1000.0,
        )?;
        e.pseudoslam.registration_angular_deg.check(
            "errors.pseudoslam.registration_angular_deg",
            0.0,
            360.0,
        )?;
        Ok(())
    }

    /// What the pixel engine (PseudoSLAM's) cannot simulate.
    fn validate_engine(&self) -> Result<(), SimError> {
        let e = &self.errors;
        if self.engine == Engine::Pseudoslam {
            if e.sensor_noise.severity > 0.0
                && e.sensor_noise.range_sigma_m.hi()
                    + e.sensor_noise.spurious_prob.hi()
                    + e.sensor_noise.dropout_prob.hi()
                    > 0.0
            {
                return Err(SimError::config("errors.sensor_noise", "range noise needs engine \"exact\" (PseudoSLAM has only its beam offset: errors.pseudoslam)".into()));
            }
            if e.glass.severity > 0.0 && e.glass.wall_fraction.hi() > 0.0 {
                return Err(SimError::config(
                    "errors.glass",
                    "glass walls need engine \"exact\" (the pixel world has no wall segments)"
                        .into(),
                ));
            }
            if e.people.severity > 0.0 && e.people.count.hi() > 0.0
                || e.glass.severity > 0.0 && e.glass.doors.hi() > 0.0
                || !self.furniture.clutter.is_off()
            {
                return Err(SimError::config(
                    "errors",
                    "people, open doors and clutter need engine \"exact\"".into(),
                ));
            }
        }
        Ok(())
    }
}

fn positive(key: &str, v: f64) -> Result<(), SimError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SimError::config(
            key,
            format!("expected a positive number, got {v}"),
        ))
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), SimError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(SimError::config(
            key,
            format!("expected a number >= 0, got {v}"),
        ))
    }
}

fn within(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), SimError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(SimError::config(
            key,
            format!("expected {lo} to {hi}, got {v}"),
        ))
    }
}
