//! trajectory.csv's columns, for every runner and for `simulate`: which
//! extras (bus voltages, bus frequencies), in which frequency unit, named
//! by generator (G1..Gn) or by bus number and machine id. The bus
//! measurements themselves come from [`BusMeter`], one definition for all.
//!
//! A participant's own trajectory.csv (the plant's, in lockstep) is always
//! written in the canonical form (speeds in pu, bus frequencies in Hz,
//! G1..Gn): the orchestrator reads it back exactly and writes the final
//! file in the form asked for, as the in-process runner does.

use crate::error::Error;
use num_complex::Complex64;
use std::fmt::Write as _;

/// What trajectory.csv holds beyond t, delta, omega, Pe, u (and Efd, Pm).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Columns {
    /// Every bus's |V|, pu.
    pub voltage: bool,
    /// Every bus's frequency.
    pub frequency: bool,
    /// None: machine speeds in pu, bus frequencies in Hz (the default).
    pub frequency_unit: Option<FrequencyUnit>,
    /// Name machine columns `B<bus>_<id>` instead of G1..Gn.
    pub by_bus: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrequencyUnit {
    Pu,
    Hz,
}

impl Columns {
    /// From the `[output]` keys (or the same command-line options): an
    /// error names the key and the value.
    pub fn parse(columns: &[String], unit: &str, names: &str) -> Result<Columns, Error> {
        let mut c = Columns::default();
        for x in columns {
            match x.as_str() {
                "voltage" => c.voltage = true,
                "frequency" => c.frequency = true,
                other => {
                    return Err(Error::Results(format!("columns: '{other}' is not a column set (voltage, frequency)")));
                }
            }
        }
        c.frequency_unit = match unit {
            "" => None,
            "pu" => Some(FrequencyUnit::Pu),
            "hz" | "Hz" => Some(FrequencyUnit::Hz),
            other => {
                return Err(Error::Results(format!("frequency_unit = '{other}': use \"pu\" or \"hz\"")));
            }
        };
        c.by_bus = match names {
            "" | "generator" => false,
            "bus" => true,
            other => {
                return Err(Error::Results(format!("column_names = '{other}': use \"generator\" or \"bus\"")));
            }
        };
        Ok(c)
    }

    /// The canonical form a participant writes (extras kept, names and
    /// units as by default).
    pub fn canonical(self) -> Columns {
        Columns { frequency_unit: None, by_bus: false, ..self }
    }

    fn speed_in_hz(&self) -> bool {
        self.frequency_unit == Some(FrequencyUnit::Hz)
    }

    fn bus_frequency_in_pu(&self) -> bool {
        self.frequency_unit == Some(FrequencyUnit::Pu)
    }

    /// The header line (no newline): t_s, then delta, omega (or f), Pe, u
    /// per machine, Efd and Pm with controls, |V| and f per bus.
    pub fn header(&self, machines: &[MachineName], with_controls: bool, bus_ids: &[u32]) -> String {
        let mut h = String::from("t_s");
        let speed = if self.speed_in_hz() { "f_hz" } else { "omega_pu" };
        let mut per_machine = vec!["delta_rad", speed, "pe_pu", "u_pu"];
        if with_controls {
            per_machine.extend(["efd_pu", "pm_pu"]);
        }
        for prefix in per_machine {
            for m in machines {
                let _ = write!(h, ",{prefix}_{}", m.column(self.by_bus));
            }
        }
        if self.voltage {
            for b in bus_ids {
                let _ = write!(h, ",v_pu_B{b}");
            }
        }
        if self.frequency {
            let prefix = if self.bus_frequency_in_pu() { "f_pu_B" } else { "f_hz_B" };
            for b in bus_ids {
                let _ = write!(h, ",{prefix}{b}");
            }
        }
        h
    }

    /// A machine speed (pu) in this file's unit.
    pub fn speed(&self, omega_pu: f64, f0_hz: f64) -> f64 {
        if self.speed_in_hz() { omega_pu * f0_hz } else { omega_pu }
    }

    /// A bus frequency (Hz) in this file's unit.
    pub fn bus_frequency(&self, f_hz: f64, f0_hz: f64) -> f64 {
        if self.bus_frequency_in_pu() { f_hz / f0_hz } else { f_hz }
    }

    /// Number of per-bus values a row carries after the machines' own.
    pub fn bus_values(&self, n_bus: usize) -> usize {
        n_bus * (usize::from(self.voltage) + usize::from(self.frequency))
    }
}

/// A machine as the columns can name it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MachineName {
    /// G1..Gn.
    pub name: String,
    pub bus: u32,
    /// PSS/E's machine id ("1" by default).
    pub id: String,
}

impl MachineName {
    pub fn of_case(case: &plant_sim::Case) -> Vec<MachineName> {
        case.generator
            .iter()
            .map(|g| MachineName { name: g.name.clone(), bus: g.bus, id: g.machine_id.clone() })
            .collect()
    }

    /// `G3`, or `B32_1` by bus and id (an id's characters other than
    /// letters and digits become '_', so the name stays one CSV token).
    pub fn column(&self, by_bus: bool) -> String {
        if !by_bus {
            return self.name.clone();
        }
        let id: String = self.id.trim().chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
        format!("B{}_{}", self.bus, if id.is_empty() { "1".to_string() } else { id })
    }
}

/// Every bus's voltage magnitude and frequency at each tick, from the
/// plant's network solution: f = f0 + (d theta/dt)/(2 pi), the angle's step
/// since the previous tick taken the short way round (f0 at tick 0).
/// Buffers are reused: nothing is allocated per tick once sized.
#[derive(Debug, Default)]
pub struct BusMeter {
    v: Vec<Complex64>,
    work: Vec<Complex64>,
    prev_angle: Vec<f64>,
    /// |V| per bus, pu (after [`observe`](Self::observe)).
    pub v_pu: Vec<f64>,
    /// Frequency per bus, Hz.
    pub f_hz: Vec<f64>,
}

impl BusMeter {
    /// Measure the buses at the plant's present tick.
    pub fn observe(&mut self, plant: &plant_sim::Plant, f0_hz: f64, tick_s: f64) {
        plant.bus_voltages_into(&mut self.v, &mut self.work);
        let n = self.v.len();
        self.v_pu.resize(n, 0.0);
        self.f_hz.resize(n, f0_hz);
        for (x, v) in self.v_pu.iter_mut().zip(&self.v) {
            *x = v.norm();
        }
        if self.prev_angle.len() == n {
            for (i, v) in self.v.iter().enumerate() {
                let mut d = v.arg() - self.prev_angle[i];
                d -= (d / std::f64::consts::TAU).round() * std::f64::consts::TAU;
                self.f_hz[i] = f0_hz + d / (std::f64::consts::TAU * tick_s);
            }
        }
        self.prev_angle.clear();
        self.prev_angle.extend(self.v.iter().map(|v| v.arg()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn machines() -> Vec<MachineName> {
        vec![
            MachineName { name: "G1".into(), bus: 39, id: "1".into() },
            MachineName { name: "G2".into(), bus: 31, id: "ST ".into() },
        ]
    }

    #[test]
    fn headers_name_units_and_machines() {
        let c = Columns::parse(&["voltage".into(), "frequency".into()], "hz", "bus").unwrap();
        let h = c.header(&machines(), false, &[1, 2]);
        assert_eq!(
            h,
            "t_s,delta_rad_B39_1,delta_rad_B31_ST,f_hz_B39_1,f_hz_B31_ST,pe_pu_B39_1,pe_pu_B31_ST,u_pu_B39_1,u_pu_B31_ST,v_pu_B1,v_pu_B2,f_hz_B1,f_hz_B2"
        );
        let pu = Columns::parse(&["frequency".into()], "pu", "").unwrap();
        assert!(pu.header(&machines(), true, &[7]).ends_with(
            "omega_pu_G1,omega_pu_G2,pe_pu_G1,pe_pu_G2,u_pu_G1,u_pu_G2,efd_pu_G1,efd_pu_G2,pm_pu_G1,pm_pu_G2,f_pu_B7"
        ));
        assert_eq!(pu.bus_frequency(60.3, 60.0), 60.3 / 60.0);
        assert_eq!(c.speed(1.01, 50.0), 1.01 * 50.0);
        assert_eq!(
            Columns::default().header(&machines(), false, &[1]),
            Columns::parse(&[], "", "generator").unwrap().header(&machines(), false, &[1])
        );
    }

    #[test]
    fn bad_keys_are_named() {
        assert_eq!(
            Columns::parse(&["angle".into()], "", "").unwrap_err().to_string(),
            "columns: 'angle' is not a column set (voltage, frequency)"
        );
        assert!(Columns::parse(&[], "rad/s", "").unwrap_err().to_string().starts_with("frequency_unit = 'rad/s'"));
        assert!(Columns::parse(&[], "", "id").unwrap_err().to_string().starts_with("column_names = 'id'"));
    }
}
