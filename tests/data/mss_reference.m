% mss_reference.m: reference values of Fossen's MSS toolbox for tests/test_wind.py and
% tests/test_waves.py, written to tests/data/mss_reference.json (see tests/data/README.md).
%
% Run from the repository root with GNU Octave and an unmodified MSS checkout:
%
%   MSS_ROOT=/path/to/MSS MSS_COMMIT=<commit> octave --no-gui --norc --quiet \
%       tests/data/mss_reference.m
%
% It calls MSS's own blendermann94, waveSpectrum and waveDirectionalSpectrum; nothing of MSS is
% copied here. Every number is written with 17 significant digits (exact doubles).

mss_root = getenv('MSS_ROOT');
if isempty(mss_root), error('set MSS_ROOT to an MSS checkout'); end
addpath(genpath(fullfile(mss_root, 'LIBRARY')));
addpath(genpath(fullfile(mss_root, 'GNC')));
addpath(fullfile(mss_root, 'HYDRO'));

num = @(x) sprintf('%.17g', x);
vec = @(x) ['[' strjoin(arrayfun(num, x(:).', 'UniformOutput', false), ',') ']'];
parts = {};

% --- Blendermann (1994): all 17 vessel types over gamma_r = 0..180 deg -----------------------
gamma_r = (0:2:180)' * pi / 180;
% Two windage sets: MSS's exWindForce.m research vessel, and an Otter-sized craft.
windage = [12.3, 160.7, 434.8, 5.1, 1.48, 55.0;
           8.0, 0.35, 0.58, 0.23, 0.05, 2.0];
blend = {};
for s = 1:rows(windage)
  w = windage(s, :);
  for k = 1:17
    [tau_w, CX, CY, CK, CN] = blendermann94(gamma_r, w(1), w(2), w(3), w(4), w(5), w(6), k);
    blend{end + 1} = sprintf(['{"vessel_no":%d,"V_r":%s,"AFw":%s,"ALw":%s,"sH":%s,' ...
        '"sL":%s,"Loa":%s,"gamma_r":%s,"CX":%s,"CY":%s,"CK":%s,"CN":%s,' ...
        '"tau_X":%s,"tau_Y":%s,"tau_N":%s}'], k, num(w(1)), num(w(2)), num(w(3)), ...
        num(w(4)), num(w(5)), num(w(6)), vec(gamma_r), vec(CX), vec(CY), vec(CK), vec(CN), ...
        vec(tau_w(1, :)), vec(tau_w(2, :)), vec(tau_w(3, :)));
  end
end
parts{end + 1} = ['"blendermann94":[' strjoin(blend, ',') ']'];

% --- waveSpectrum: every kind 1..8, over grids that start at w = 0 ----------------------------
W_ship = linspace(0, 4, 401)';
W_small = linspace(0, 30, 601)';
cases = {1, [0.78, 3.1], W_ship;      % Bretschneider (A, B)
         2, 15.0, W_ship;             % Pierson-Moskowitz (Vwind20)
         3, [3.0, 9.0], W_ship;       % ITTC-modified PM (Hs, T0)
         4, [3.0, 7.8], W_ship;       % ITTC-modified PM (Hs, T1)
         5, [3.0, 6.4], W_ship;       % ITTC-modified PM (Hs, Tz)
         6, [12.0, 100e3], W_ship;    % JONSWAP (Vwind10, fetch)
         7, [3.0, 0.8, 3.3], W_ship;  % JONSWAP (Hs, w0, gamma)
         7, [3.0, 0.8, 0], W_ship;    % JONSWAP, gamma from the DNV formula (k <= 3.6)
         7, [1.0, 1.5, 0], W_ship;    % JONSWAP, DNV formula with 3.6 < k <= 5
         7, [0.2, 1.4, 0], W_ship;    % JONSWAP, DNV formula with k > 5 (gamma = 1)
         8, [3.0, 0.7], W_ship;       % Torsethaugen, wind-sea dominated
         8, [2.0, 0.4], W_ship;       % Torsethaugen, swell dominated
         3, [0.1, 1.2], W_small;      % ITTC-modified PM at the paper boat's scale
         7, [0.1, 5.0, 3.3], W_small; % JONSWAP at the paper boat's scale
         8, [0.1, 5.0], W_small};     % Torsethaugen at the paper boat's scale
spec = {};
for c = 1:rows(cases)
  S = waveSpectrum(cases{c, 1}, cases{c, 2}, cases{c, 3}, 0);
  spec{end + 1} = sprintf('{"spectrum_type":%d,"parameters":%s,"w":%s,"S":%s}', ...
      cases{c, 1}, vec(cases{c, 2}), vec(cases{c, 3}), vec(S));
end
parts{end + 1} = ['"wave_spectrum":[' strjoin(spec, ',') ']'];

% --- waveDirectionalSpectrum, with the uniform draws it made ---------------------------------
% Each call draws rand() once per direction (when spreading), then once per frequency; the
% same state is set again afterwards and those draws are recorded, so a port can replay them.
dcases = {'Modified PM', [3.0, 0.8], 100, 4.0, true, 16;
          'JONSWAP', [2.0, 1.0, 3.3], 120, 3.0, true, 24;
          'Torsethaugen', [3.0, 0.7], 150, 4.0, false, 16};
dirs = {};
for c = 1:rows(dcases)
  rand('state', 1000 + c);
  [S_M, Omega, Amp, S, M, mu] = waveDirectionalSpectrum(dcases{c, 1}, dcases{c, 2}, ...
      dcases{c, 3}, dcases{c, 4}, dcases{c, 5}, dcases{c, 6});
  ndir = dcases{c, 6} * dcases{c, 5};
  rand('state', 1000 + c);
  u = rand(ndir + dcases{c, 3}, 1);
  dirs{end + 1} = sprintf(['{"spectrum":"%s","parameters":%s,"num_freq_intervals":%d,' ...
      '"omega_max":%s,"spreading":%s,"num_directions":%d,"uniforms":%s,"Omega":%s,' ...
      '"S":%s,"M":%s,"mu":%s,"S_M":%s,"Amp":%s}'], dcases{c, 1}, vec(dcases{c, 2}), ...
      dcases{c, 3}, num(dcases{c, 4}), mat2str(dcases{c, 5}), dcases{c, 6}, vec(u), ...
      vec(Omega), vec(S), vec(M), vec(mu), vec(S_M.'), vec(Amp.'));
end
parts{end + 1} = ['"wave_directional_spectrum":[' strjoin(dirs, ',') ']'];

prov = sprintf(['"_provenance":{"mss_repository":"https://github.com/cybergalactic/MSS",' ...
    '"mss_commit":"%s","octave_version":"%s","script":"tests/data/mss_reference.m",' ...
    '"layout":"S_M and Amp are frequencies x directions, flattened row by row (C order)"}'], ...
    getenv('MSS_COMMIT'), version());
fid = fopen('tests/data/mss_reference.json', 'w');
fprintf(fid, '{%s,%s}\n', prov, strjoin(parts, ','));
fclose(fid);
disp('wrote tests/data/mss_reference.json');
