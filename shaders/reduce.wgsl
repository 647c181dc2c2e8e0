// Per-workgroup partial sums of the series.csv columns, mirroring
// CpuEngine::sample: the host adds the partials in f64.
// Each workgroup of 256 spheres writes one Partial (common.wgsl).

// Its globals are declared by its binding table (src/engine/gpu/reduce.rs):
// names, types and access modes there.

// A private copy, set first thing by each entry point: see common.wgsl.
var<private> params: Params;

const REDUCE_BLOCK: u32 = 256u;

var<workgroup> energies: array<vec4<f32>, 256>;
var<workgroup> mass_max: array<vec4<f32>, 256>;
var<workgroup> tallies: array<vec4<u32>, 256>;

@compute @workgroup_size(256)
fn reduce(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32,
          @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let block = wid.x + wid.y * groups.x;
    let i = block * REDUCE_BLOCK + lid;
    var e = vec4<f32>(0.0);
    var m = vec4<f32>(0.0);
    var t = vec4<u32>(0u);
    if (i < params.n_spheres) {
        let mass = 1.0 / vel_im[i].w;
        let s = status_of(cell_status[i].w);
        if (s == ACTIVE) {
            let v = vel_im[i].xyz;
            let w = omega_ii[i];
            let lifted = from_domain_min(params, cell_status[i].xyz, pos_r[i].xyz);
            e = vec4<f32>(
                0.5 * mass * dot(v, v),
                0.5 * dot(w.xyz, w.xyz) / w.w,
                -mass * dot(params.gravity_m_s2, lifted),
                force_e[i].w,
            );
            var below = 0.0;
            if (params.discharge_on != 0u && lifted.z + params.domain_min_m.z < params.count_below_z_m) {
                below = mass;
            }
            m = vec4<f32>(below, torque_o[i].w, length(v), 0.0);
            t = vec4<u32>(counts[i].x, counts[i].y, 1u, 0u);
        } else if (s == DISCHARGED) {
            m = vec4<f32>(mass, 0.0, 0.0, 0.0);
        } else {
            t = vec4<u32>(0u, 0u, 0u, 1u);
        }
    }
    energies[lid] = e;
    mass_max[lid] = m;
    tallies[lid] = t;
    workgroupBarrier();
    for (var half = REDUCE_BLOCK / 2u; half > 0u; half = half / 2u) {
        if (lid < half) {
            energies[lid] += energies[lid + half];
            let a = mass_max[lid];
            let b = mass_max[lid + half];
            mass_max[lid] = vec4<f32>(a.x + b.x, max(a.y, b.y), max(a.z, b.z), 0.0);
            tallies[lid] += tallies[lid + half];
        }
        workgroupBarrier();
    }
    if (lid == 0u && block * REDUCE_BLOCK < params.n_spheres) {
        partials[block] = Partial(energies[0], mass_max[0], tallies[0]);
    }
}
