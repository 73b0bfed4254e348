use lcorom::{implicit, model, Wing, WingParams};
use lcorom::model::Residual;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args[1].parse().unwrap();
    let b3: f64 = args[2].parse().unwrap();
    let rtol: f64 = args[3].parse().unwrap();
    let w = Wing::new(WingParams { n_elements: n, root_stiffness: Some(3e5), beta3: b3, damping_stiffness: args[4].parse().unwrap(), ..Default::default() }).unwrap();
    let mut w0 = vec![0.0; w.dim()];
    for (i, name) in w.dof_names().iter().enumerate() { if name.starts_with("theta") { w0[i] = 0.02; } }
    let t = std::time::Instant::now();
    let r = implicit::simulate(&w, 80.0, 2.0, &w0, None, rtol, rtol*1e-3);
    match r { Ok(tr) => println!("ok {:?} {:?}", tr.stats, t.elapsed()), Err(e) => println!("err {e}") }
    let t = std::time::Instant::now();
    let r = model::simulate(&w, 80.0, 2.0, &w0, None, None, &Default::default(), &mut |_, _| false);
    match r { Ok(tr) => println!("rk45 ok {:?} {:?}", tr.stats, t.elapsed()), Err(e) => println!("rk45 err {e}") }
}
