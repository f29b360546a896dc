//! Generated cases for scaling studies: NE-39 tiled into copies tied by lines.

use crate::case::{Branch, BusKind, Case};

/// Bus-number offset between copies (copy k has buses 100k+1 ..= 100k+39).
pub const COPY_BUS_OFFSET: u32 = 100;

/// `copies` NE-39 systems in a chain; neighbouring copies are tied by two
/// 345 kV lines (bus 16 to bus 16 and bus 26 to bus 4, r = 0.001,
/// x = 0.02, b = 0.2 pu). Only copy 0 keeps a slack bus; the other copies'
/// bus 31 becomes PV at MATPOWER's solved slack output (677.871 MW), so the
/// ties carry little power. Generators are G1..G(10 copies), copy by copy.
pub fn ne39_tiled(copies: usize) -> Case {
    tiled(&Case::ne39(), copies)
}

/// `copies` of an NE-39 case of any origin (the built-in one, or one read
/// from RAW/DYR with its machine models and controls, which are copied
/// too), tied as [`ne39_tiled`] says.
pub fn tiled(base: &Case, copies: usize) -> Case {
    let m = base.generator.len();
    let mut controls = crate::controls::Controls::default();
    for k in 0..copies {
        let at = |g: usize| m * k + g;
        controls.exciters.extend(base.dyr_controls.exciters.iter().map(|(g, e)| (at(*g), e.clone())));
        controls.governors.extend(base.dyr_controls.governors.iter().map(|(g, e)| (at(*g), e.clone())));
        controls.stabilizers.extend(base.dyr_controls.stabilizers.iter().map(|(g, e)| (at(*g), e.clone())));
    }
    let mut case = Case {
        name: format!("{}x{copies}", base.name),
        title: format!("{copies} copies of the New England 39-bus system tied by lines"),
        base_mva: base.base_mva,
        frequency_hz: base.frequency_hz,
        bus: Vec::new(),
        load: Vec::new(),
        shunt: Vec::new(),
        branch: Vec::new(),
        generator: Vec::new(),
        dyr_controls: controls,
        dyr_file: base.dyr_file.clone(),
    };
    for k in 0..copies {
        let off = COPY_BUS_OFFSET * k as u32;
        for b in &base.bus {
            let mut b = b.clone();
            b.id += off;
            if k > 0 && b.kind == BusKind::Slack {
                b.kind = BusKind::Pv;
            }
            case.bus.push(b);
        }
        for l in &base.load {
            let mut l = l.clone();
            l.bus += off;
            case.load.push(l);
        }
        for s in &base.shunt {
            let mut s = s.clone();
            s.bus += off;
            case.shunt.push(s);
        }
        for br in &base.branch {
            let mut br = br.clone();
            br.from += off;
            br.to += off;
            case.branch.push(br);
        }
        for (g, gen_) in base.generator.iter().enumerate() {
            let mut gen_ = gen_.clone();
            gen_.bus += off;
            gen_.name = format!("G{}", m * k + g + 1);
            case.generator.push(gen_);
        }
        if k + 1 < copies {
            let next = off + COPY_BUS_OFFSET;
            for (a, b) in [(16, 16), (26, 4)] {
                case.branch.push(Branch {
                    from: off + a,
                    to: next + b,
                    r_pu: 0.001,
                    x_pu: 0.02,
                    b_pu: 0.2,
                    tap: 1.0,
                    shift_deg: 0.0,
                    ckt: "1".into(),
                });
            }
        }
    }
    case.validate().expect("the tiled case is valid");
    case
}
