//! Print the analytic model's range at a few powers.
fn main() {
    let mut d = tagtwin_core::Device::default();
    d.antennas.push(tagtwin_core::Antenna {
        gain_dbi: 4.0,
        beamwidth_deg: 80.0,
        ..Default::default()
    });
    let m = tagtwin_locate::analytic::AnalyticModel::from_device(&d);
    use tagtwin_locate::model::ReadModel;
    for tx in [12.0, 20.0, 30.0] {
        println!("{tx} dBm: range {:.2} m", m.max_range_m(tx));
    }
}
