fn main() {
    for &(m, k, n) in &[(128usize, 256usize, 256usize), (64, 256, 256), (128, 43, 256), (256, 128, 256), (256,256,128), (1, 39, 256), (1, 256, 256)] {
        let a = vec![0.5f32; m * k];
        let b = vec![0.25f32; k * n];
        let mut c = vec![0.0f32; m * n];
        let iters = (2e9 / (2.0 * (m * k * n) as f64)) as usize + 10;
        rl::mm(m, k, n, &a, &b, &mut c);
        let t = std::time::Instant::now();
        for _ in 0..iters { rl::mm(m, k, n, &a, &b, &mut c); }
        let dt = t.elapsed().as_secs_f64() / iters as f64;
        println!("{m}x{k}x{n}: {:.2} us  {:.1} GFLOP/s", dt * 1e6, 2.0 * (m * k * n) as f64 / dt / 1e9);
    }
}
